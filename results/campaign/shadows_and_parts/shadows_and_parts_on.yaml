# Too-close shadows and round parts (docs/perception.md, Too-close shadows, Round parts): the
# "on" side of the campaigns in results/campaign/shadows_and_parts/.
perception_node:
  ros__parameters:
    memory_too_close_shadows: true
    memory_round_parts: true
