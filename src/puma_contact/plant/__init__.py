"""The plant: the scene (robot and wall), its environment models, disturbances and sensors."""
