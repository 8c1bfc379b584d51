"""The tilting quadrotor in Meshcat: the room, the drone, the live view, the recorded
``replay.html`` and the live playback of a saved log."""
