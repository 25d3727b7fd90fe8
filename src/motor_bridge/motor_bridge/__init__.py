"""CAN bridge to MIT mini-cheetah motor controllers (python-can), with a firmware emulator."""
