from fbswarm.cli import main

raise SystemExit(main())
