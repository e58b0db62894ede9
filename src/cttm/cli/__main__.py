"""`python -m cttm.cli …` runs the `cttm` command."""

from cttm.cli import main

if __name__ == "__main__":
    main()
