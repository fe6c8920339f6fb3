"""The runnable jobs on top of the library: the showcase demo, the mission on the twin, the
replanning experiment and its demo, the mapping run, the recognizer's training. ``bench/``
measures them; the CLI starts them."""
