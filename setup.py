"""Build hook of fe_frog: the compiled loop of the reduced models, a cffi extension.

Everything else is in pyproject.toml. cffi runs ``fe_frog/cloop/build.py`` by path and
compiles ``loop.c`` with the header it generates from ``loop_layout.py`` into
``fe_frog.cloop._loop``. The extension is optional: without a C compiler the package
installs, and the loop is built on first use where it can be (see cloop.py).
"""

from setuptools import setup

setup(cffi_modules=["fe_frog/cloop/build.py:ffibuilder"])
