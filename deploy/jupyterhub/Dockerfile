# The single-user image for Zero to JupyterHub (z2jh-values.yaml): Jupyter's minimal image with
# labkit's pinned environment, labkit installed from /opt/labkit (its data/ and firmware/ with
# it). Build from the repository's root:
#
#   docker build -f deploy/jupyterhub/Dockerfile -t registry.example.edu/labkit-singleuser:main .
FROM quay.io/jupyter/minimal-notebook:python-3.11
USER root
COPY --chown=${NB_UID}:${NB_GID} . /opt/labkit
USER ${NB_UID}
RUN pip install --no-cache-dir -r /opt/labkit/environment.txt \
 && PYTHONWARNINGS=ignore pip install --no-cache-dir --no-deps -e /opt/labkit \
 && etc="$(python -c 'import sys; print(sys.prefix)')/etc/jupyter" && mkdir -p "$etc" \
 && cp /opt/labkit/deploy/jupyter/jupyter_server_config.json "$etc/"
ENV OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 LABKIT_SOURCE=recorded
