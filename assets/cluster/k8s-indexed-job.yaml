# A sphere-twin sweep as a Kubernetes Indexed Job: one pod per shard, the shard index from
# JOB_COMPLETION_INDEX, the shard count from the job's completions. Outputs go to a shared
# volume (a ReadWriteMany PersistentVolumeClaim named sphere-twin-out); merge them when the
# job has completed:
#
#   kubectl apply -f assets/cluster/k8s-indexed-job.yaml
#   kubectl wait --for=condition=complete job/sphere-twin-sweep --timeout=2h
#   # then, in any pod with the volume mounted (or on a machine that sees it):
#   twin merge /out/gaussian_roughness/shard_* --out /out/gaussian_roughness/merged
#
# The image holds the repository with a release build of `twin` at /app/target/release/twin
# (e.g. FROM rust:1.95, COPY . /app, RUN cargo build --release -p twin). A pod that fails is
# retried and skips the runs already in its shard's folder.
apiVersion: batch/v1
kind: Job
metadata:
  name: sphere-twin-sweep
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimitPerIndex: 3
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: sweep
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
              /app/target/release/twin sweep "$SPEC"
              --shard "${JOB_COMPLETION_INDEX}/${SHARDS}"
              --jobs 2 --quiet
              --out "/out/${name}/shard_${JOB_COMPLETION_INDEX}"
          resources:
            requests:
              cpu: "2"
              memory: 1Gi
          volumeMounts:
            - name: out
              mountPath: /out
      volumes:
        - name: out
          persistentVolumeClaim:
            claimName: sphere-twin-out
