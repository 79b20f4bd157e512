"""Median per-stage times of the simulated world (the same as `apvlm bench`), printed as JSON."""

from apvlm.app.bench import main

if __name__ == "__main__":
    print(main())
