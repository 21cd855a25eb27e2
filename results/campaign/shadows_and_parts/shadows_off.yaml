# The memory before too-close shadows (docs/perception.md, Too-close shadows): the "before" side
# of results/campaign/shadows_and_parts/ on the code where the option is the default.
perception_node:
  ros__parameters:
    memory_too_close_shadows: false
