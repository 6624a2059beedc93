# trms_recorder, added by trms-bringup --record DIR (bag_path is set to DIR).
trms_recorder:
  ros__parameters:
    storage: mcap
