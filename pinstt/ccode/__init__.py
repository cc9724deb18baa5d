"""Generated C99 controller: the certified tube and the two-stage law as dependency-free C."""
