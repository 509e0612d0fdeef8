"""The `gcrl-ltl` command line: sub-commands and what they print.
"""
