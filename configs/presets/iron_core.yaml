# The first-principles iron-core torque curve (docs/torque_curve.md): by our physics the
# zero-tilt detents are then tilt-unstable, so open-loop spin is not expected to hold.
preset: default
name: iron_core
curve: {kind: shipped, name: iron_core, scale: 1.0}
