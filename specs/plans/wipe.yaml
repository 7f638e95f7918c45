# Wipe: reach down next to the nearest marker, then follow the dirt with atomic steps, each
# toward the unwiped marker nearest the tool, pressing 1 cm into the table (the markers'
# path curves: no fixed push sequence fits every seed).
description: reach the dirt, then track the nearest unwiped marker while pressing
steps:
  - primitive: reach
    params: {pos: "xy(unwiped_nearest, 0.82)"}
  - primitive: atomic
    params: {action: "toward(xy(unwiped_nearest, 0.79))"}
    repeat: 300
