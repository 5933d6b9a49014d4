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
# deploy/jupyterhub/jupyterhub_config.py sets, measured by tests/system/test_jupyterhub.py
# (README.md, "Limits"). Not tested here: there is no Kubernetes on the machines labkit's CI
# runs on; the single-server config is what the test starts.

hub:
  config:
    JupyterHub:
      # One account per student: each signs up at /hub/signup with a password of their own
      # and logs in once the instructor approves it at /hub/authorize (sign up first, as
      # "instructor": an admin is approved at once). A university login instead: oauthenticator
      # or ltiauthenticator (README.md, "Who logs in"). A shared class password lets anyone who
      # knows it log in as anyone: only by choice, and the hook below refuses a placeholder.
      authenticator_class: native
      concurrent_spawn_limit: 20       # a lecture room logging in in the same minute
    NativeAuthenticator:
      open_signup: false               # the instructor approves each account
      minimum_password_length: 10
      check_common_password: true
      allowed_failed_logins: 5         # then a minute's wait: no guessing
      seconds_before_next_try: 60
    Authenticator:
      admin_users: [instructor]
      allow_all: true                  # every approved account
  # NativeAuthenticator 1.3.0 predates JupyterHub 6 (every login an HTTP 500): with a chart
  # whose hub is JupyterHub 6, copy the bridge at the top of jupyterhub_config.py's "native"
  # branch into this hook too (not tested here: no Kubernetes on labkit's CI machines).
  extraConfig:
    labkit-login: |
      import os, nativeauthenticator
      c.JupyterHub.template_paths = [os.path.join(os.path.dirname(nativeauthenticator.__file__), "templates")]
      # a shared password, if one was chosen, must be a real one
      for key in ("user_password", "admin_password"):
          value = str(c.SharedPasswordAuthenticator.get(key, "") or "")
          if c.JupyterHub.authenticator_class == "shared-password" and (
                  len(value) < 12 or "change me" in value.lower()):
              raise SystemExit(f"SharedPasswordAuthenticator.{key} is empty, short or a placeholder")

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
