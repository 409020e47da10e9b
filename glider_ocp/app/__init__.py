"""The application layer: the only code that knows argparse or writes user files.

``files`` (output folders, atomic writes, CSV, JSON, figures), ``plots`` (every plot, each
taking an ``ax``), ``report`` (the design report and its sections), ``cli`` (the console
script) and ``commands`` (one module per command: its options and its run function).
"""
