from flaptui.entry import main

main()
