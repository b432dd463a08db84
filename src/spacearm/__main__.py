from spacearm.cli import main

raise SystemExit(main())
