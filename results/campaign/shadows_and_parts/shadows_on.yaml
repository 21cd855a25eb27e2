# Too-close shadows alone (docs/perception.md, Too-close shadows): the "shadows" side of
# results/campaign/shadows_and_parts/shadows_325.
perception_node:
  ros__parameters:
    memory_too_close_shadows: true
