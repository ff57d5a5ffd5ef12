from hetswarm.cli import main

main()
