"""The ``xbg`` command line: the only package that parses argv."""
