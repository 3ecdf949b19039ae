from rearrange.cli import main

raise SystemExit(main())
