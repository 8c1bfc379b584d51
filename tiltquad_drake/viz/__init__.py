"""Generic Meshcat helpers: recording (frame schedule, recorded poses and visibility, StaticHtml
export), the HUD overlay, the drone drawn from primitives, and replay of a saved log.

Nothing here knows a vehicle's scene: each vehicle draws its own in ``<vehicle>/scene/`` and
registers it with :mod:`tiltquad_drake.vehicles`. Import the module you need.
"""
