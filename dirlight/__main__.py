from dirlight.cli import main

raise SystemExit(main())
