# dexfarm on Kubernetes: the two stages as Indexed Jobs (each pod reads its shard index from
# JOB_COMPLETION_INDEX), then a merge Job. Example, not tested in CI (see README "Running on a
# cluster"): the SLURM path is what CI runs on a real scheduler.
#
#   kubectl apply -f scripts/k8s/indexed-job.yaml -l stage=objects   # the PVC and the object stage
#   kubectl wait --for=condition=complete job/dexfarm-objects --timeout=24h
#   kubectl apply -f scripts/k8s/indexed-job.yaml -l stage=scenes
#   kubectl wait --for=condition=complete job/dexfarm-scenes --timeout=24h
#   kubectl apply -f scripts/k8s/indexed-job.yaml -l stage=merge
#
# Keep `completions` and `--shard-count` equal. A pod that is killed leaves no half-written
# shard; Kubernetes retries it (backoffLimitPerIndex) and the retry redoes only its missing units.
# The image needs the `synth` binary (e.g. built from this repository: `cargo build --release`).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: dexfarm-data
  labels: {app: dexfarm, stage: objects}
spec:
  accessModes: [ReadWriteMany]          # every pod writes its shards into the same folder
  resources: {requests: {storage: 50Gi}}
---
apiVersion: batch/v1
kind: Job
metadata:
  name: dexfarm-objects
  labels: {app: dexfarm, stage: objects}
spec:
  completionMode: Indexed
  completions: 16
  parallelism: 16
  backoffLimitPerIndex: 3
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: synth
          image: ghcr.io/your-lab/dexfarm:latest
          command: ["/bin/sh", "-c"]
          # exit code 3 = finished, some items failed (failures.jsonl): not a pod failure
          args: ["synth --stage objects --shard-count 16 --threads 8 --out /data/ds --scenes 2000 --objects 5 --quiet; rc=$?; [ $rc -eq 3 ] && rc=0; exit $rc"]
          resources: {requests: {cpu: "8", memory: 8Gi}, limits: {cpu: "8", memory: 8Gi}}
          volumeMounts: [{name: data, mountPath: /data}]
      volumes: [{name: data, persistentVolumeClaim: {claimName: dexfarm-data}}]
---
apiVersion: batch/v1
kind: Job
metadata:
  name: dexfarm-scenes
  labels: {app: dexfarm, stage: scenes}
spec:
  completionMode: Indexed
  completions: 16
  parallelism: 16
  backoffLimitPerIndex: 3
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: synth
          image: ghcr.io/your-lab/dexfarm:latest
          command: ["/bin/sh", "-c"]
          args: ["synth --stage scenes --shard-count 16 --threads 8 --out /data/ds --scenes 2000 --objects 5 --quiet; rc=$?; [ $rc -eq 3 ] && rc=0; exit $rc"]
          resources: {requests: {cpu: "8", memory: 8Gi}, limits: {cpu: "8", memory: 8Gi}}
          volumeMounts: [{name: data, mountPath: /data}]
      volumes: [{name: data, persistentVolumeClaim: {claimName: dexfarm-data}}]
---
apiVersion: batch/v1
kind: Job
metadata:
  name: dexfarm-merge
  labels: {app: dexfarm, stage: merge}
spec:
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: synth
          image: ghcr.io/your-lab/dexfarm:latest
          command: ["/bin/sh", "-c", "synth merge --out /data/ds && synth validate /data/ds"]
          volumeMounts: [{name: data, mountPath: /data}]
      volumes: [{name: data, persistentVolumeClaim: {claimName: dexfarm-data}}]
