# trms_recorder, added by trms launch --record DIR (bag_path is set to DIR).
trms_recorder:
  ros__parameters:
    storage: mcap
