from dirlight.cli import entry

if __name__ == "__main__":  # guarded: a spawned child process re-imports this module as __mp_main__
    entry()
