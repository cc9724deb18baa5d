# expect: :3:17: not a text file in UTF-8
spec: ../../../specs/quadrotor.stl
description: café
