"""The rig: serial protocols, actuation, tracker, safety, emulator and the HIL experiment."""
