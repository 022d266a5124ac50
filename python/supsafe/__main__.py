from .cli.main import main

# Guarded: multiprocessing's spawn start method re-imports the main module (as __mp_main__) in each
# child; `python -m supsafe ...` must not run the CLI again there.
if __name__ == "__main__":
    raise SystemExit(main())
