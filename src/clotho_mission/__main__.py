from clotho_mission.cli.main import main

raise SystemExit(main())
