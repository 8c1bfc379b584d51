"""A point mass on a line pulled to a setpoint by a PD controller: a tiltquad-drake vehicle
registered from its own package (entry point ``pointmass`` of group ``tiltquad.vehicles``)."""
