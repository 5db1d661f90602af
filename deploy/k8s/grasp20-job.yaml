# grasp20 as a Kubernetes Indexed Job over 8 shards, then one merge Job. Commands: deploy/k8s/README.md.
#   kubectl apply -f deploy/k8s/grasp20-job.yaml
#   kubectl wait --for=condition=complete job/partgrasp-grasp20 --timeout=2h
#   kubectl patch job partgrasp-grasp20-merge --type=merge -p '{"spec":{"suspend":false}}'
# Each pod gets JOB_COMPLETION_INDEX from the Job controller; Kubernetes does not pass `completions`,
# so PARTGRASP_SHARD_COUNT carries it and must equal `completions` (tests/deploy.rs checks it).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: partgrasp-runs
spec:
  accessModes: ["ReadWriteMany"]   # every shard's pod and the merge write and read the same runs/
  resources:
    requests:
      storage: 10Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: partgrasp-grasp20
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimit: 16
  template:
    spec:
      # OnFailure restarts the container in the same pod, so a crashed shard keeps its index and
      # --resume-if-exists continues its run directory.
      restartPolicy: OnFailure
      containers:
        - name: shard
          image: partgrasp:latest
          command:
            - partgrasp
            - run
            - scenarios/grasp20.toml
            - --out
            - /runs/grasp20/k8s/shard-$(JOB_COMPLETION_INDEX)
            - --resume-if-exists
            - --quiet
            - --threads
            - "2"
          env:
            - name: PARTGRASP_SHARD_COUNT
              value: "8"
          resources:
            requests: { cpu: "2", memory: 4Gi }
            limits: { memory: 8Gi }
          volumeMounts:
            - { name: runs, mountPath: /runs }
      volumes:
        - name: runs
          persistentVolumeClaim: { claimName: partgrasp-runs }
---
# Created suspended: Kubernetes has no dependency between Jobs, so it is resumed once the shards'
# Job is complete (the `kubectl patch` above).
apiVersion: batch/v1
kind: Job
metadata:
  name: partgrasp-grasp20-merge
spec:
  suspend: true
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: partgrasp:latest
          command:
            - sh
            - -c
            - partgrasp merge /runs/grasp20/k8s/shard-* --out /runs/grasp20/k8s/merged
          volumeMounts:
            - { name: runs, mountPath: /runs }
      volumes:
        - name: runs
          persistentVolumeClaim: { claimName: partgrasp-runs }
