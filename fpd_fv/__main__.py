"""``python -m fpd_fv CASE_DIR [--overwrite]``; see :mod:`fpd_fv.cli`."""

import sys

from fpd_fv.cli import main

if __name__ == "__main__":
    sys.exit(main())
