# Zero to JupyterHub on Kubernetes (the jupyterhub Helm chart, https://z2jh.jupyter.org) for a
# labkit class:
#
#   helm upgrade --install labkit jupyterhub --repo https://hub.jupyter.org/helm-chart/ \
#        --version <a chart whose hub is JupyterHub 6> --values deploy/jupyterhub/z2jh-values.yaml
#
# (the single-user servers run jupyterhub 6.1.1, pinned in environment.txt: hub and servers
# should share JupyterHub's major version)
#
# The image is deploy/jupyterhub/Dockerfile (labkit's pinned environment, labkit installed
# from /opt/labkit); build and push it, then put its name below. The limits are the ones
# deploy/jupyterhub/jupyterhub_config.py sets, measured by tests/test_jupyterhub.py
# (README.md, "Limits"). Not tested here: there is no Kubernetes on the machines labkit's CI
# runs on; the single-server config is what the test starts.

hub:
  config:
    JupyterHub:
      authenticator_class: shared-password
      concurrent_spawn_limit: 20       # a lecture room logging in in the same minute
    Authenticator:
      admin_users: [instructor]
      allow_all: true
    SharedPasswordAuthenticator:
      user_password: "change me: the class password"      # or a secret: hub.existingSecret
      admin_password: "change me: the instructor's password"

singleuser:
  image:
    name: registry.example.edu/labkit-singleuser   # docker build -f deploy/jupyterhub/Dockerfile .
    tag: "main"
  defaultUrl: /lab
  memory:
    limit: 1G
    guarantee: 512M
  cpu:
    limit: 1
    guarantee: 0.25
  extraEnv:
    OMP_NUM_THREADS: "1"                # one BLAS thread per kernel (small matrices)
    OPENBLAS_NUM_THREADS: "1"
    LABKIT_SOURCE: recorded
  storage:
    capacity: 2Gi
    # Submissions: every student's exercises/ folder is also a folder of one shared volume
    # (named after the student), which the instructor's server mounts whole at /srv/submissions
    # to collect and grade (README.md, "Collecting and grading"). The claim "labkit-submissions"
    # (ReadWriteMany, e.g. NFS) is made once by the cluster's administrator.
    extraVolumes:
      - name: submissions
        persistentVolumeClaim:
          claimName: labkit-submissions
    extraVolumeMounts:
      - name: submissions
        mountPath: /home/jovyan/submit
        subPath: "{username}"
  lifecycleHooks:
    postStart:
      exec:
        # the same pull the link does, at every start: new notebooks arrive, a student's
        # edits are kept (nbgitpuller merges, never overwrites)
        command: ["gitpuller", "https://github.com/your-course/labkit", "main", "labkit"]

cull:
  enabled: true
  timeout: 3600                         # stop a server idle for an hour
  every: 600
