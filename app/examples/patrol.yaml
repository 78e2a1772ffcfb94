# Patrol plan for the example shop (examples/layout.yaml) seen by the simulated camera.
# Written by `python -m app.simulation.shop`; schema and every key: docs/worker.md.
camera:
  id: sim-1
  source: simulated
  settle_frames: 0
  simulated: {layout: layout.yaml, seed: 1, distance_mm: 620.0, slot_pitch_mm: 200.0}
calibration: simulated
trigger: {mode: timer, interval_s: 5.0}
fusion: {frames: 3, min_frames: 2, max_spread_mm: 0.5}
stations:
- id: L01-01-A
  spindles:
  - spindle: L01-01-1
    roi: [653, 0, 706, 558]
  - spindle: L01-01-2
    roi: [653, 518, 706, 561]
- id: L01-01-B
  spindles:
  - spindle: L01-01-3
    roi: [653, 0, 706, 558]
  - spindle: L01-01-4
    roi: [653, 518, 706, 561]
- id: L01-02-A
  spindles:
  - spindle: L01-02-1
    roi: [653, 0, 706, 558]
  - spindle: L01-02-2
    roi: [653, 518, 706, 561]
- id: L01-02-B
  spindles:
  - spindle: L01-02-3
    roi: [653, 0, 706, 558]
  - spindle: L01-02-4
    roi: [653, 518, 706, 561]
- id: L01-03-A
  spindles:
  - spindle: L01-03-1
    roi: [653, 0, 706, 558]
  - spindle: L01-03-2
    roi: [653, 518, 706, 561]
- id: L01-03-B
  spindles:
  - spindle: L01-03-3
    roi: [653, 0, 706, 558]
  - spindle: L01-03-4
    roi: [653, 518, 706, 561]
- id: L01-04-A
  spindles:
  - spindle: L01-04-1
    roi: [653, 0, 706, 558]
  - spindle: L01-04-2
    roi: [653, 518, 706, 561]
- id: L01-04-B
  spindles:
  - spindle: L01-04-3
    roi: [653, 0, 706, 558]
  - spindle: L01-04-4
    roi: [653, 518, 706, 561]
- id: L01-05-A
  spindles:
  - spindle: L01-05-1
    roi: [653, 0, 706, 558]
  - spindle: L01-05-2
    roi: [653, 518, 706, 561]
- id: L01-05-B
  spindles:
  - spindle: L01-05-3
    roi: [653, 0, 706, 558]
  - spindle: L01-05-4
    roi: [653, 518, 706, 561]
- id: L01-06-A
  spindles:
  - spindle: L01-06-1
    roi: [653, 0, 706, 558]
  - spindle: L01-06-2
    roi: [653, 518, 706, 561]
- id: L01-06-B
  spindles:
  - spindle: L01-06-3
    roi: [653, 0, 706, 558]
  - spindle: L01-06-4
    roi: [653, 518, 706, 561]
- id: L01-07-A
  spindles:
  - spindle: L01-07-1
    roi: [653, 0, 706, 558]
  - spindle: L01-07-2
    roi: [653, 518, 706, 561]
- id: L01-07-B
  spindles:
  - spindle: L01-07-3
    roi: [653, 0, 706, 558]
  - spindle: L01-07-4
    roi: [653, 518, 706, 561]
- id: L01-08-A
  spindles:
  - spindle: L01-08-1
    roi: [653, 0, 706, 558]
  - spindle: L01-08-2
    roi: [653, 518, 706, 561]
- id: L01-08-B
  spindles:
  - spindle: L01-08-3
    roi: [653, 0, 706, 558]
  - spindle: L01-08-4
    roi: [653, 518, 706, 561]
- id: L01-09-A
  spindles:
  - spindle: L01-09-1
    roi: [653, 0, 706, 558]
  - spindle: L01-09-2
    roi: [653, 518, 706, 561]
- id: L01-09-B
  spindles:
  - spindle: L01-09-3
    roi: [653, 0, 706, 558]
  - spindle: L01-09-4
    roi: [653, 518, 706, 561]
- id: L01-10-A
  spindles:
  - spindle: L01-10-1
    roi: [653, 0, 706, 558]
  - spindle: L01-10-2
    roi: [653, 518, 706, 561]
- id: L01-10-B
  spindles:
  - spindle: L01-10-3
    roi: [653, 0, 706, 558]
  - spindle: L01-10-4
    roi: [653, 518, 706, 561]
- id: L01-11-A
  spindles:
  - spindle: L01-11-1
    roi: [653, 0, 706, 558]
  - spindle: L01-11-2
    roi: [653, 518, 706, 561]
- id: L01-11-B
  spindles:
  - spindle: L01-11-3
    roi: [653, 0, 706, 558]
  - spindle: L01-11-4
    roi: [653, 518, 706, 561]
- id: L01-12-A
  spindles:
  - spindle: L01-12-1
    roi: [653, 0, 706, 558]
  - spindle: L01-12-2
    roi: [653, 518, 706, 561]
- id: L01-12-B
  spindles:
  - spindle: L01-12-3
    roi: [653, 0, 706, 558]
  - spindle: L01-12-4
    roi: [653, 518, 706, 561]
- id: L02-12-A
  spindles:
  - spindle: L02-12-1
    roi: [653, 0, 706, 558]
  - spindle: L02-12-2
    roi: [653, 518, 706, 561]
- id: L02-12-B
  spindles:
  - spindle: L02-12-3
    roi: [653, 0, 706, 558]
  - spindle: L02-12-4
    roi: [653, 518, 706, 561]
- id: L02-11-A
  spindles:
  - spindle: L02-11-1
    roi: [653, 0, 706, 558]
  - spindle: L02-11-2
    roi: [653, 518, 706, 561]
- id: L02-11-B
  spindles:
  - spindle: L02-11-3
    roi: [653, 0, 706, 558]
  - spindle: L02-11-4
    roi: [653, 518, 706, 561]
- id: L02-10-A
  spindles:
  - spindle: L02-10-1
    roi: [653, 0, 706, 558]
  - spindle: L02-10-2
    roi: [653, 518, 706, 561]
- id: L02-10-B
  spindles:
  - spindle: L02-10-3
    roi: [653, 0, 706, 558]
  - spindle: L02-10-4
    roi: [653, 518, 706, 561]
- id: L02-09-A
  spindles:
  - spindle: L02-09-1
    roi: [653, 0, 706, 558]
  - spindle: L02-09-2
    roi: [653, 518, 706, 561]
- id: L02-09-B
  spindles:
  - spindle: L02-09-3
    roi: [653, 0, 706, 558]
  - spindle: L02-09-4
    roi: [653, 518, 706, 561]
- id: L02-08-A
  spindles:
  - spindle: L02-08-1
    roi: [653, 0, 706, 558]
  - spindle: L02-08-2
    roi: [653, 518, 706, 561]
- id: L02-08-B
  spindles:
  - spindle: L02-08-3
    roi: [653, 0, 706, 558]
  - spindle: L02-08-4
    roi: [653, 518, 706, 561]
- id: L02-07-A
  spindles:
  - spindle: L02-07-1
    roi: [653, 0, 706, 558]
  - spindle: L02-07-2
    roi: [653, 518, 706, 561]
- id: L02-07-B
  spindles:
  - spindle: L02-07-3
    roi: [653, 0, 706, 558]
  - spindle: L02-07-4
    roi: [653, 518, 706, 561]
- id: L02-06-A
  spindles:
  - spindle: L02-06-1
    roi: [653, 0, 706, 558]
  - spindle: L02-06-2
    roi: [653, 518, 706, 561]
- id: L02-06-B
  spindles:
  - spindle: L02-06-3
    roi: [653, 0, 706, 558]
  - spindle: L02-06-4
    roi: [653, 518, 706, 561]
- id: L02-05-A
  spindles:
  - spindle: L02-05-1
    roi: [653, 0, 706, 558]
  - spindle: L02-05-2
    roi: [653, 518, 706, 561]
- id: L02-05-B
  spindles:
  - spindle: L02-05-3
    roi: [653, 0, 706, 558]
  - spindle: L02-05-4
    roi: [653, 518, 706, 561]
- id: L02-04-A
  spindles:
  - spindle: L02-04-1
    roi: [653, 0, 706, 558]
  - spindle: L02-04-2
    roi: [653, 518, 706, 561]
- id: L02-04-B
  spindles:
  - spindle: L02-04-3
    roi: [653, 0, 706, 558]
  - spindle: L02-04-4
    roi: [653, 518, 706, 561]
- id: L02-03-A
  spindles:
  - spindle: L02-03-1
    roi: [653, 0, 706, 558]
  - spindle: L02-03-2
    roi: [653, 518, 706, 561]
- id: L02-03-B
  spindles:
  - spindle: L02-03-3
    roi: [653, 0, 706, 558]
  - spindle: L02-03-4
    roi: [653, 518, 706, 561]
- id: L02-02-A
  spindles:
  - spindle: L02-02-1
    roi: [653, 0, 706, 558]
  - spindle: L02-02-2
    roi: [653, 518, 706, 561]
- id: L02-02-B
  spindles:
  - spindle: L02-02-3
    roi: [653, 0, 706, 558]
  - spindle: L02-02-4
    roi: [653, 518, 706, 561]
- id: L02-01-A
  spindles:
  - spindle: L02-01-1
    roi: [653, 0, 706, 558]
  - spindle: L02-01-2
    roi: [653, 518, 706, 561]
- id: L02-01-B
  spindles:
  - spindle: L02-01-3
    roi: [653, 0, 706, 558]
  - spindle: L02-01-4
    roi: [653, 518, 706, 561]
- id: L03-01-A
  spindles:
  - spindle: L03-01-1
    roi: [653, 0, 706, 558]
  - spindle: L03-01-2
    roi: [653, 518, 706, 561]
- id: L03-01-B
  spindles:
  - spindle: L03-01-3
    roi: [653, 0, 706, 558]
  - spindle: L03-01-4
    roi: [653, 518, 706, 561]
- id: L03-02-A
  spindles:
  - spindle: L03-02-1
    roi: [653, 0, 706, 558]
  - spindle: L03-02-2
    roi: [653, 518, 706, 561]
- id: L03-02-B
  spindles:
  - spindle: L03-02-3
    roi: [653, 0, 706, 558]
  - spindle: L03-02-4
    roi: [653, 518, 706, 561]
- id: L03-03-A
  spindles:
  - spindle: L03-03-1
    roi: [653, 0, 706, 558]
  - spindle: L03-03-2
    roi: [653, 518, 706, 561]
- id: L03-03-B
  spindles:
  - spindle: L03-03-3
    roi: [653, 0, 706, 558]
  - spindle: L03-03-4
    roi: [653, 518, 706, 561]
- id: L03-04-A
  spindles:
  - spindle: L03-04-1
    roi: [653, 0, 706, 558]
  - spindle: L03-04-2
    roi: [653, 518, 706, 561]
- id: L03-04-B
  spindles:
  - spindle: L03-04-3
    roi: [653, 0, 706, 558]
  - spindle: L03-04-4
    roi: [653, 518, 706, 561]
- id: L03-05-A
  spindles:
  - spindle: L03-05-1
    roi: [653, 0, 706, 558]
  - spindle: L03-05-2
    roi: [653, 518, 706, 561]
- id: L03-05-B
  spindles:
  - spindle: L03-05-3
    roi: [653, 0, 706, 558]
  - spindle: L03-05-4
    roi: [653, 518, 706, 561]
- id: L03-06-A
  spindles:
  - spindle: L03-06-1
    roi: [653, 0, 706, 558]
  - spindle: L03-06-2
    roi: [653, 518, 706, 561]
- id: L03-06-B
  spindles:
  - spindle: L03-06-3
    roi: [653, 0, 706, 558]
  - spindle: L03-06-4
    roi: [653, 518, 706, 561]
- id: L03-07-A
  spindles:
  - spindle: L03-07-1
    roi: [653, 0, 706, 558]
  - spindle: L03-07-2
    roi: [653, 518, 706, 561]
- id: L03-07-B
  spindles:
  - spindle: L03-07-3
    roi: [653, 0, 706, 558]
  - spindle: L03-07-4
    roi: [653, 518, 706, 561]
- id: L03-08-A
  spindles:
  - spindle: L03-08-1
    roi: [653, 0, 706, 558]
  - spindle: L03-08-2
    roi: [653, 518, 706, 561]
- id: L03-08-B
  spindles:
  - spindle: L03-08-3
    roi: [653, 0, 706, 558]
  - spindle: L03-08-4
    roi: [653, 518, 706, 561]
- id: L03-09-A
  spindles:
  - spindle: L03-09-1
    roi: [653, 0, 706, 558]
  - spindle: L03-09-2
    roi: [653, 518, 706, 561]
- id: L03-09-B
  spindles:
  - spindle: L03-09-3
    roi: [653, 0, 706, 558]
  - spindle: L03-09-4
    roi: [653, 518, 706, 561]
- id: L03-10-A
  spindles:
  - spindle: L03-10-1
    roi: [653, 0, 706, 558]
  - spindle: L03-10-2
    roi: [653, 518, 706, 561]
- id: L03-10-B
  spindles:
  - spindle: L03-10-3
    roi: [653, 0, 706, 558]
  - spindle: L03-10-4
    roi: [653, 518, 706, 561]
- id: L03-11-A
  spindles:
  - spindle: L03-11-1
    roi: [653, 0, 706, 558]
  - spindle: L03-11-2
    roi: [653, 518, 706, 561]
- id: L03-11-B
  spindles:
  - spindle: L03-11-3
    roi: [653, 0, 706, 558]
  - spindle: L03-11-4
    roi: [653, 518, 706, 561]
- id: L03-12-A
  spindles:
  - spindle: L03-12-1
    roi: [653, 0, 706, 558]
  - spindle: L03-12-2
    roi: [653, 518, 706, 561]
- id: L03-12-B
  spindles:
  - spindle: L03-12-3
    roi: [653, 0, 706, 558]
  - spindle: L03-12-4
    roi: [653, 518, 706, 561]
- id: L04-12-A
  spindles:
  - spindle: L04-12-1
    roi: [653, 0, 706, 558]
  - spindle: L04-12-2
    roi: [653, 518, 706, 561]
- id: L04-12-B
  spindles:
  - spindle: L04-12-3
    roi: [653, 0, 706, 558]
  - spindle: L04-12-4
    roi: [653, 518, 706, 561]
- id: L04-11-A
  spindles:
  - spindle: L04-11-1
    roi: [653, 0, 706, 558]
  - spindle: L04-11-2
    roi: [653, 518, 706, 561]
- id: L04-11-B
  spindles:
  - spindle: L04-11-3
    roi: [653, 0, 706, 558]
  - spindle: L04-11-4
    roi: [653, 518, 706, 561]
- id: L04-10-A
  spindles:
  - spindle: L04-10-1
    roi: [653, 0, 706, 558]
  - spindle: L04-10-2
    roi: [653, 518, 706, 561]
- id: L04-10-B
  spindles:
  - spindle: L04-10-3
    roi: [653, 0, 706, 558]
  - spindle: L04-10-4
    roi: [653, 518, 706, 561]
- id: L04-09-A
  spindles:
  - spindle: L04-09-1
    roi: [653, 0, 706, 558]
  - spindle: L04-09-2
    roi: [653, 518, 706, 561]
- id: L04-09-B
  spindles:
  - spindle: L04-09-3
    roi: [653, 0, 706, 558]
  - spindle: L04-09-4
    roi: [653, 518, 706, 561]
- id: L04-08-A
  spindles:
  - spindle: L04-08-1
    roi: [653, 0, 706, 558]
  - spindle: L04-08-2
    roi: [653, 518, 706, 561]
- id: L04-08-B
  spindles:
  - spindle: L04-08-3
    roi: [653, 0, 706, 558]
  - spindle: L04-08-4
    roi: [653, 518, 706, 561]
- id: L04-07-A
  spindles:
  - spindle: L04-07-1
    roi: [653, 0, 706, 558]
  - spindle: L04-07-2
    roi: [653, 518, 706, 561]
- id: L04-07-B
  spindles:
  - spindle: L04-07-3
    roi: [653, 0, 706, 558]
  - spindle: L04-07-4
    roi: [653, 518, 706, 561]
- id: L04-06-A
  spindles:
  - spindle: L04-06-1
    roi: [653, 0, 706, 558]
  - spindle: L04-06-2
    roi: [653, 518, 706, 561]
- id: L04-06-B
  spindles:
  - spindle: L04-06-3
    roi: [653, 0, 706, 558]
  - spindle: L04-06-4
    roi: [653, 518, 706, 561]
- id: L04-05-A
  spindles:
  - spindle: L04-05-1
    roi: [653, 0, 706, 558]
  - spindle: L04-05-2
    roi: [653, 518, 706, 561]
- id: L04-05-B
  spindles:
  - spindle: L04-05-3
    roi: [653, 0, 706, 558]
  - spindle: L04-05-4
    roi: [653, 518, 706, 561]
- id: L04-04-A
  spindles:
  - spindle: L04-04-1
    roi: [653, 0, 706, 558]
  - spindle: L04-04-2
    roi: [653, 518, 706, 561]
- id: L04-04-B
  spindles:
  - spindle: L04-04-3
    roi: [653, 0, 706, 558]
  - spindle: L04-04-4
    roi: [653, 518, 706, 561]
- id: L04-03-A
  spindles:
  - spindle: L04-03-1
    roi: [653, 0, 706, 558]
  - spindle: L04-03-2
    roi: [653, 518, 706, 561]
- id: L04-03-B
  spindles:
  - spindle: L04-03-3
    roi: [653, 0, 706, 558]
  - spindle: L04-03-4
    roi: [653, 518, 706, 561]
- id: L04-02-A
  spindles:
  - spindle: L04-02-1
    roi: [653, 0, 706, 558]
  - spindle: L04-02-2
    roi: [653, 518, 706, 561]
- id: L04-02-B
  spindles:
  - spindle: L04-02-3
    roi: [653, 0, 706, 558]
  - spindle: L04-02-4
    roi: [653, 518, 706, 561]
- id: L04-01-A
  spindles:
  - spindle: L04-01-1
    roi: [653, 0, 706, 558]
  - spindle: L04-01-2
    roi: [653, 518, 706, 561]
- id: L04-01-B
  spindles:
  - spindle: L04-01-3
    roi: [653, 0, 706, 558]
  - spindle: L04-01-4
    roi: [653, 518, 706, 561]
- id: L05-01-A
  spindles:
  - spindle: L05-01-1
    roi: [653, 0, 706, 558]
  - spindle: L05-01-2
    roi: [653, 518, 706, 561]
- id: L05-01-B
  spindles:
  - spindle: L05-01-3
    roi: [653, 0, 706, 558]
  - spindle: L05-01-4
    roi: [653, 518, 706, 561]
- id: L05-02-A
  spindles:
  - spindle: L05-02-1
    roi: [653, 0, 706, 558]
  - spindle: L05-02-2
    roi: [653, 518, 706, 561]
- id: L05-02-B
  spindles:
  - spindle: L05-02-3
    roi: [653, 0, 706, 558]
  - spindle: L05-02-4
    roi: [653, 518, 706, 561]
- id: L05-03-A
  spindles:
  - spindle: L05-03-1
    roi: [653, 0, 706, 558]
  - spindle: L05-03-2
    roi: [653, 518, 706, 561]
- id: L05-03-B
  spindles:
  - spindle: L05-03-3
    roi: [653, 0, 706, 558]
  - spindle: L05-03-4
    roi: [653, 518, 706, 561]
- id: L05-04-A
  spindles:
  - spindle: L05-04-1
    roi: [653, 0, 706, 558]
  - spindle: L05-04-2
    roi: [653, 518, 706, 561]
- id: L05-04-B
  spindles:
  - spindle: L05-04-3
    roi: [653, 0, 706, 558]
  - spindle: L05-04-4
    roi: [653, 518, 706, 561]
- id: L05-05-A
  spindles:
  - spindle: L05-05-1
    roi: [653, 0, 706, 558]
  - spindle: L05-05-2
    roi: [653, 518, 706, 561]
- id: L05-05-B
  spindles:
  - spindle: L05-05-3
    roi: [653, 0, 706, 558]
  - spindle: L05-05-4
    roi: [653, 518, 706, 561]
- id: L05-06-A
  spindles:
  - spindle: L05-06-1
    roi: [653, 0, 706, 558]
  - spindle: L05-06-2
    roi: [653, 518, 706, 561]
- id: L05-06-B
  spindles:
  - spindle: L05-06-3
    roi: [653, 0, 706, 558]
  - spindle: L05-06-4
    roi: [653, 518, 706, 561]
- id: L05-07-A
  spindles:
  - spindle: L05-07-1
    roi: [653, 0, 706, 558]
  - spindle: L05-07-2
    roi: [653, 518, 706, 561]
- id: L05-07-B
  spindles:
  - spindle: L05-07-3
    roi: [653, 0, 706, 558]
  - spindle: L05-07-4
    roi: [653, 518, 706, 561]
- id: L05-08-A
  spindles:
  - spindle: L05-08-1
    roi: [653, 0, 706, 558]
  - spindle: L05-08-2
    roi: [653, 518, 706, 561]
- id: L05-08-B
  spindles:
  - spindle: L05-08-3
    roi: [653, 0, 706, 558]
  - spindle: L05-08-4
    roi: [653, 518, 706, 561]
- id: L05-09-A
  spindles:
  - spindle: L05-09-1
    roi: [653, 0, 706, 558]
  - spindle: L05-09-2
    roi: [653, 518, 706, 561]
- id: L05-09-B
  spindles:
  - spindle: L05-09-3
    roi: [653, 0, 706, 558]
  - spindle: L05-09-4
    roi: [653, 518, 706, 561]
- id: L05-10-A
  spindles:
  - spindle: L05-10-1
    roi: [653, 0, 706, 558]
  - spindle: L05-10-2
    roi: [653, 518, 706, 561]
- id: L05-10-B
  spindles:
  - spindle: L05-10-3
    roi: [653, 0, 706, 558]
  - spindle: L05-10-4
    roi: [653, 518, 706, 561]
- id: L05-11-A
  spindles:
  - spindle: L05-11-1
    roi: [653, 0, 706, 558]
  - spindle: L05-11-2
    roi: [653, 518, 706, 561]
- id: L05-11-B
  spindles:
  - spindle: L05-11-3
    roi: [653, 0, 706, 558]
  - spindle: L05-11-4
    roi: [653, 518, 706, 561]
- id: L05-12-A
  spindles:
  - spindle: L05-12-1
    roi: [653, 0, 706, 558]
  - spindle: L05-12-2
    roi: [653, 518, 706, 561]
- id: L05-12-B
  spindles:
  - spindle: L05-12-3
    roi: [653, 0, 706, 558]
  - spindle: L05-12-4
    roi: [653, 518, 706, 561]
- id: L06-12-A
  spindles:
  - spindle: L06-12-1
    roi: [704, 0, 603, 548]
  - spindle: L06-12-2
    roi: [704, 528, 603, 551]
- id: L06-12-B
  spindles:
  - spindle: L06-12-3
    roi: [704, 0, 603, 548]
  - spindle: L06-12-4
    roi: [704, 528, 603, 551]
- id: L06-11-A
  spindles:
  - spindle: L06-11-1
    roi: [704, 0, 603, 548]
  - spindle: L06-11-2
    roi: [704, 528, 603, 551]
- id: L06-11-B
  spindles:
  - spindle: L06-11-3
    roi: [704, 0, 603, 548]
  - spindle: L06-11-4
    roi: [704, 528, 603, 551]
- id: L06-10-A
  spindles:
  - spindle: L06-10-1
    roi: [704, 0, 603, 548]
  - spindle: L06-10-2
    roi: [704, 528, 603, 551]
- id: L06-10-B
  spindles:
  - spindle: L06-10-3
    roi: [704, 0, 603, 548]
  - spindle: L06-10-4
    roi: [704, 528, 603, 551]
- id: L06-09-A
  spindles:
  - spindle: L06-09-1
    roi: [704, 0, 603, 548]
  - spindle: L06-09-2
    roi: [704, 528, 603, 551]
- id: L06-09-B
  spindles:
  - spindle: L06-09-3
    roi: [704, 0, 603, 548]
  - spindle: L06-09-4
    roi: [704, 528, 603, 551]
- id: L06-08-A
  spindles:
  - spindle: L06-08-1
    roi: [704, 0, 603, 548]
  - spindle: L06-08-2
    roi: [704, 528, 603, 551]
- id: L06-08-B
  spindles:
  - spindle: L06-08-3
    roi: [704, 0, 603, 548]
  - spindle: L06-08-4
    roi: [704, 528, 603, 551]
- id: L06-07-A
  spindles:
  - spindle: L06-07-1
    roi: [704, 0, 603, 548]
  - spindle: L06-07-2
    roi: [704, 528, 603, 551]
- id: L06-07-B
  spindles:
  - spindle: L06-07-3
    roi: [704, 0, 603, 548]
  - spindle: L06-07-4
    roi: [704, 528, 603, 551]
- id: L06-06-A
  spindles:
  - spindle: L06-06-1
    roi: [704, 0, 603, 548]
  - spindle: L06-06-2
    roi: [704, 528, 603, 551]
- id: L06-06-B
  spindles:
  - spindle: L06-06-3
    roi: [704, 0, 603, 548]
  - spindle: L06-06-4
    roi: [704, 528, 603, 551]
- id: L06-05-A
  spindles:
  - spindle: L06-05-1
    roi: [704, 0, 603, 548]
  - spindle: L06-05-2
    roi: [704, 528, 603, 551]
- id: L06-05-B
  spindles:
  - spindle: L06-05-3
    roi: [704, 0, 603, 548]
  - spindle: L06-05-4
    roi: [704, 528, 603, 551]
- id: L06-04-A
  spindles:
  - spindle: L06-04-1
    roi: [704, 0, 603, 548]
  - spindle: L06-04-2
    roi: [704, 528, 603, 551]
- id: L06-04-B
  spindles:
  - spindle: L06-04-3
    roi: [704, 0, 603, 548]
  - spindle: L06-04-4
    roi: [704, 528, 603, 551]
- id: L06-03-A
  spindles:
  - spindle: L06-03-1
    roi: [704, 0, 603, 548]
  - spindle: L06-03-2
    roi: [704, 528, 603, 551]
- id: L06-03-B
  spindles:
  - spindle: L06-03-3
    roi: [704, 0, 603, 548]
  - spindle: L06-03-4
    roi: [704, 528, 603, 551]
- id: L06-02-A
  spindles:
  - spindle: L06-02-1
    roi: [704, 0, 603, 548]
  - spindle: L06-02-2
    roi: [704, 528, 603, 551]
- id: L06-02-B
  spindles:
  - spindle: L06-02-3
    roi: [704, 0, 603, 548]
  - spindle: L06-02-4
    roi: [704, 528, 603, 551]
- id: L06-01-A
  spindles:
  - spindle: L06-01-1
    roi: [704, 0, 603, 548]
  - spindle: L06-01-2
    roi: [704, 528, 603, 551]
- id: L06-01-B
  spindles:
  - spindle: L06-01-3
    roi: [704, 0, 603, 548]
  - spindle: L06-01-4
    roi: [704, 528, 603, 551]
