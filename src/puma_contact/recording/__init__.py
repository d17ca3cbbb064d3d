"""Recording: the per-tick record layout, MCAP (writer, schemas, readback), Foxglove, Rerun, replay."""
