# A cas_sim study on Kubernetes: an Indexed Job of K shards (each pod runs
# `cas_sim ... --shard auto/K`, its index from JOB_COMPLETION_INDEX) and a
# merge Job, in the project's image (docker/Dockerfile: cas-surveillance).
# A retried pod keeps its index and resumes its shard folder (only the runs it
# is missing run again), so retries are safe. Kubernetes has no dependencies
# between Jobs: start the merge once the shards are complete.
#
#   kubectl apply -f docker/k8s/study-job.yaml              # the volume, the shards and the merge Job (suspended)
#   kubectl wait --for=condition=complete --timeout=24h job/cas-study
#   kubectl patch job cas-study-merge --type=merge -p '{"spec":{"suspend":false}}'
#   kubectl wait --for=condition=complete job/cas-study-merge   # results in the volume: /results/study/
#
# K is written twice: `completions` and --shard auto/K (keep them equal);
# `parallelism` is how many pods run at once. The volume must be mountable by
# every pod at once (ReadWriteMany, e.g. NFS or CephFS) when pods land on
# several nodes. tests/tools/k8s_manifest.py checks this file (and that
# cas_sim accepts its command lines).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: cas-results
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 10Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: cas-study
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  backoffLimit: 8
  template:
    spec:
      restartPolicy: Never
      securityContext: {runAsUser: 10001, runAsGroup: 10001, fsGroup: 10001}
      containers:
        - name: shard
          image: cas-surveillance:latest
          imagePullPolicy: IfNotPresent
          command: ["sh", "-c"]
          args:
            - >-
              exec cas_sim --scenario /opt/cas/scenarios/paper.yaml --runs 50
              --strategy comm_aware,lawnmower --sweep channel.snr_threshold_db=14,18,22
              --shard auto/4 --jobs 1 --out /results/study/shard-$JOB_COMPLETION_INDEX
          resources:
            requests: {cpu: "1", memory: 512Mi}
            limits: {memory: 2Gi}
          volumeMounts:
            - {name: results, mountPath: /results}
      volumes:
        - name: results
          persistentVolumeClaim: {claimName: cas-results}
---
apiVersion: batch/v1
kind: Job
metadata:
  name: cas-study-merge
spec:
  suspend: true
  backoffLimit: 2
  template:
    spec:
      restartPolicy: Never
      securityContext: {runAsUser: 10001, runAsGroup: 10001, fsGroup: 10001}
      containers:
        - name: merge
          image: cas-surveillance:latest
          imagePullPolicy: IfNotPresent
          command: ["sh", "-c"]
          args:
            - >-
              exec cas_sim merge --out /results/study
              /results/study/shard-0 /results/study/shard-1 /results/study/shard-2 /results/study/shard-3
          volumeMounts:
            - {name: results, mountPath: /results}
      volumes:
        - name: results
          persistentVolumeClaim: {claimName: cas-results}
