# Outputs that would hurt, from the hostile review: each must exit 2 with the words given,
# change no file in the built folder (a copy of every stage's outputs of one case) and leave
# no temporary file. Paths are relative to that folder; F is the case (stlfrag-2).
- name: verify over its own tube
  argv: [verify, --case, F.yaml, --tube, a/tube.npz, -o, a/tube.npz]
  expect: "is this run's tube input"
- name: sample over the settings
  argv: [sample, --case, F.yaml, -o, F.yaml]
  expect: "is this run's case settings input"
- name: sample over the spec
  argv: [sample, --case, F.yaml, -o, F.stl]
  expect: "is this run's spec input"
- name: simulate over the model
  argv: [simulate, --case, F.yaml, --tube, a/v.onnx, -o, a/v.onnx]
  expect: "is this run's tube input"
- name: verify whose log is its certificate
  argv: [verify, --case, F.yaml, --tube, a/tube.npz, -o, a/cert.mcap]
  expect: "is both the certificate and the log"
- name: simulate whose summary is its log
  argv: [simulate, --case, F.yaml, --tube, a/v.onnx, -o, a/sim/n.json]
  expect: "is both the log and the summary"
- name: export whose log is its certificate
  argv: [export, --case, F.yaml, --tube, a/tube.npz, --certificate, a/cert.json, -o, a/x.onnx,
         --log, a/cert.json]
  expect: "is this run's certificate input"
- name: export over the tube through a symbolic link
  argv: [export, --case, F.yaml, --tube, a/tube.npz, --certificate, a/cert.json, -o, link.onnx]
  link: {link.onnx: a/tube.npz}
  expect: "is this run's tube input"
- name: train over its collocation through a hard link
  argv: [train, --case, F.yaml, --collocation, a/c.npz, -o, hard.npz, --quiet]
  hardlink: {hard.npz: a/c.npz}
  expect: "is this run's collocation input"
- name: sample into a device
  argv: [sample, --case, F.yaml, -o, /dev/null]
  expect: "is a character device, not a regular file"
- name: sample's log into a device
  argv: [sample, --case, F.yaml, -o, a/new.npz, --log, /dev/null]
  expect: "is a character device, not a regular file"
- name: simulate into a FIFO
  argv: [simulate, --case, F.yaml, --tube, a/v.onnx, -o, pipe.mcap]
  fifo: pipe.mcap
  expect: "is a named pipe (FIFO)"
- name: train into a folder
  argv: [train, --case, F.yaml, --collocation, a/c.npz, -o, a, --quiet]
  expect: "is a folder"
- name: plot into a file
  argv: [plot, a/sim/n.mcap, -o, a/cert.json]
  expect: "is a file"
- name: derive over its base
  argv: [derive, --case, F.yaml, -o, F.yaml]
  expect: "is this run's base settings input"
- name: sweep-report over its sweep file
  argv: [sweep-report, --sweep, F.yaml, -o, F.yaml]
  expect: "is this run's sweep file input"
