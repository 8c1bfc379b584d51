"""The illumination scenario in Meshcat: road, car, drone, light cone and lit spot, live during a
run, recorded into ``replay.html``, and played back from a saved log."""
