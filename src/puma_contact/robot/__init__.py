"""The robot: MJCF loading and packaged resources, the nominal model, geometry, MuJoCo C calls."""
