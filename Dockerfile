# One image for every service of compose.yaml; the services differ by command.
FROM python:3.11-slim

ENV PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1
WORKDIR /app

# dependencies first, in a layer of their own that stays cached until pyproject.toml changes
COPY pyproject.toml README.md ./
RUN pip install --quiet . && pip uninstall --quiet -y rowsim

# setup.py is not copied: python:3.11-slim has no C compiler, so the image runs rowsim's modules as
# Python, none compiled with mypyc (same results, about 1.5x the CPU of a compiled install)
COPY shared/ shared/
COPY services/ services/
COPY rowsim/ rowsim/
RUN pip install --quiet --no-deps . && python -c "import zenoh, services.clock.core, services.metrics_api.app"

# the metrics store; mount a volume here to keep runs across `docker compose down`
RUN mkdir /data
ENV ROWSIM_DB=/data/rowsim.sqlite
EXPOSE 7447 8000
CMD ["python", "-m", "services.metrics_api", "--host", "0.0.0.0", "--port", "8000"]
