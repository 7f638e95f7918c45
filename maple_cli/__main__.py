from maple_cli.cli import main

main()
