# Dask settings for the workers of a real cluster running sava studies (docs/studies.md), the same as
# the local cluster's (sava_ros/studies/engine.py LOCAL_WORKER_CONFIG; a test keeps them equal):
#
#   DASK_CONFIG=config/dask dask worker tcp://HEAD:8786 --nworkers 8 --nthreads 1
#
# The nanny's MALLOC_TRIM_THRESHOLD_=65536 costs ~18 % CPU per point (null unsets it); the statistical
# profiler only feeds the dashboard.
distributed:
  nanny:
    pre-spawn-environ:
      MALLOC_TRIM_THRESHOLD_: null
  worker:
    profile:
      enabled: false
