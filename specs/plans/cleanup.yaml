# Cleanup: carry the spam into the bin, then push the jello onto the corner target in two
# legs. Measured: 20 of 20 over seeds 0-19 (bench/plans_custom.py), 38 of 40 over seeds 100-139.
#
# Spam first, so the pushes cannot knock it over. The spam (6 x 3.3 cm) fits the 8 cm opening
# either way, so the grasp takes the face pair nearest the current yaw (period pi/2); atomic
# calls turn the wrist to that yaw while moving over the spam, since grasp's 20 steps do not
# cover a large turn plus the descent, and reach holds the orientation. One reach covers
# ~30 cm in its 15 steps, so long moves are two reach calls (the second is a step or two
# when the first arrived).
#
# The jello is wider than the opening: it is pushed, gripper closed, at z 0.815, in two legs
# that keep the hand clear of the bin's walls (a straight diagonal push drags the hand over
# the bin's near corner): leg 1 mostly along +y to the corner's y (drifting x toward 0.02 at
# most, so that leg 2's source stays inside the push bounds, x <= 0.15), leg 2 along -x.
# Each leg: reach the source point behind the jello (its extent along the push direction D
# from its yaw, plus a gap), push by D (5 cm past the target for the gap and the push's 2 cm
# tolerance, clipped to push's 25 cm), then continue with atomic steps while the jello is
# short of the target (one push moves it at most 25 cm). Leg 1's D is
#   vec(-max(jello[0] - 0.02, 0.0), corner_target[1] - jello[1] + 0.05, 0)
# written out in full where it appears (plans have no variables).
description: carry the spam into the bin; push the jello to the corner (+y leg, then -x leg)
steps:
  - primitive: atomic           # toward the point over the spam, turning to the grasp yaw
    params: {action: "toward(spam + [0, 0, 0.12]) + vec(0, 0, 0, clip((grip_yaw(spam_yaw, pi / 2) - eef_yaw) / 0.5, -1, 1), 0)"}
    repeat: 5
  - primitive: reach
    params: {pos: "spam + [0, 0, 0.12]"}
    repeat: 2
  - primitive: grasp
    params: {pos: "spam", yaw: "grip_yaw(spam_yaw, pi / 2)"}
  - primitive: reach            # over the bin, the spam above its walls (top z 0.90)
    params: {pos: "bin + [0, 0, 0.15]"}
    repeat: 2
  - primitive: release
  - primitive: atomic           # close the gripper for pushing, wrist back to yaw -pi/2
    params: {action: "vec(0, 0, 0, clip((-pi / 2 - eef_yaw) / 0.5, -1, 1), 1)"}
    repeat: 4
  # leg 1: mostly +y
  - primitive: reach
    params: {pos: &leg1_src "xy(jello - ((abs(cos(jello_yaw) * vec(-max(jello[0] - 0.02, 0.0), corner_target[1] - jello[1] + 0.05, 0)[0] + sin(jello_yaw) * vec(-max(jello[0] - 0.02, 0.0), corner_target[1] - jello[1] + 0.05, 0)[1]) * 0.042 + abs(cos(jello_yaw) * vec(-max(jello[0] - 0.02, 0.0), corner_target[1] - jello[1] + 0.05, 0)[1] - sin(jello_yaw) * vec(-max(jello[0] - 0.02, 0.0), corner_target[1] - jello[1] + 0.05, 0)[0]) * 0.051) / (norm(vec(-max(jello[0] - 0.02, 0.0), corner_target[1] - jello[1] + 0.05, 0)) + 1e-6) + 0.035) * vec(-max(jello[0] - 0.02, 0.0), corner_target[1] - jello[1] + 0.05, 0) / (norm(vec(-max(jello[0] - 0.02, 0.0), corner_target[1] - jello[1] + 0.05, 0)) + 1e-6), 0.815)"}
    repeat: 2
  - primitive: push
    params:
      src: *leg1_src
      yaw: "-pi / 2"
      delta: "clip(vec(-max(jello[0] - 0.02, 0.0), corner_target[1] - jello[1] + 0.05, 0), -0.25, 0.25)"
  - primitive: atomic
    params: {action: "vec(0, clip((corner_target[1] - jello[1]) / 0.05, 0, 1), 0, 0, 1)"}
    repeat: 5
  # leg 2: along -x
  - primitive: reach
    params: {pos: &leg2_src "vec(jello[0] + abs(cos(jello_yaw)) * 0.042 + abs(sin(jello_yaw)) * 0.051 + 0.02, jello[1], 0.815)"}
    repeat: 2
  - primitive: push
    params:
      src: *leg2_src
      yaw: "-pi / 2"
      delta: "vec(clip(corner_target[0] - jello[0] - 0.045, -0.25, 0.25), 0, 0)"
  - primitive: atomic
    params: {action: "vec(clip((corner_target[0] - jello[0]) / 0.05, -1, 0), 0, 0, 0, 1)"}
    repeat: 3
