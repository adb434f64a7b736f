from pgexplore.cli import console_main

console_main()
