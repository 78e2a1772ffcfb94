# Patrol plan of the plant's robot for docker-compose (mounted at /config/patrol.yaml). A starting point:
# the first stations of the example shop (config/layout.yaml), with the HBVCAM on V4L2. Replace the stations
# with the plant's (one per stop of the robot; ROIs in the raw left image). Every key: docs/worker.md.
camera:
  id: hbvcam-1
  source: v4l2
  device: /dev/video0       # compose passes the camera through as /dev/video0
  width: 3840
  height: 1080
  fps: 30
  settle_frames: 5
calibration: /config/calibration.yaml   # made with `yarn-margin calibrate` (config/README.md)
trigger: {mode: http, control_host: 0.0.0.0, control_port: 8710}   # the robot announces each arrival
fusion: {frames: 5, min_frames: 2, max_spread_mm: 0.5}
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
