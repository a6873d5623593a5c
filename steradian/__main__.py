from steradian.cli import main

raise SystemExit(main())
