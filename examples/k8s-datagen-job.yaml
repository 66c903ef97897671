# Generate a large training split as a Kubernetes Indexed Job (32 shards, 8 at a time), then
# merge it with one more run of the same image:
#   aureole datagen --split train --train-ids 0-9999 --merge --out /data/floor36
# The index comes from JOB_COMPLETION_INDEX (0-based), the count from `completions`.
apiVersion: batch/v1
kind: Job
metadata:
  name: aureole-datagen
spec:
  completionMode: Indexed
  completions: 32
  parallelism: 8
  backoffLimit: 4
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: datagen
          image: aureole:latest   # any image with the `aureole` binary on its PATH
          command: ["sh", "-c"]
          args:
            - aureole datagen --split train --train-ids 0-9999 --shard "$JOB_COMPLETION_INDEX/32" --out /data/floor36
          resources:
            requests: { cpu: "2", memory: 4Gi }
          volumeMounts:
            - { name: data, mountPath: /data }
      volumes:
        - name: data
          persistentVolumeClaim: { claimName: aureole-data }
