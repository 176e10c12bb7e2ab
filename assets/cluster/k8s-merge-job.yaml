# The merge of a sweep's shards (k8s-indexed-job.yaml), as a Job of its own: apply it when
# the sweep Job has completed (`kubectl wait --for=condition=complete job/sphere-twin-sweep`).
# SPEC and SHARDS must be the sweep Job's. Every shard folder is named, so a missing or
# incomplete shard is an error of `twin merge` (a failed Job), never a silently smaller table.
apiVersion: batch/v1
kind: Job
metadata:
  name: sphere-twin-merge
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: sphere-twin:latest
          workingDir: /app
          env:
            - name: SPEC
              value: assets/studies/gaussian_roughness.toml
            - name: SHARDS
              value: "8"
          command: ["/bin/sh", "-c"]
          args:
            - >-
              name=$(basename "$SPEC" .toml) &&
              shards=$(seq 0 $((SHARDS - 1)) | sed "s|^|/out/${name}/shard_|") &&
              /app/target/release/twin merge $shards --out "/out/${name}/merged"
          resources:
            requests:
              cpu: "1"
              memory: 512Mi
          volumeMounts:
            - name: out
              mountPath: /out
      volumes:
        - name: out
          persistentVolumeClaim:
            claimName: sphere-twin-out
