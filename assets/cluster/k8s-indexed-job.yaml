# A sphere-twin sweep as a Kubernetes Indexed Job: one pod per shard, the shard index from
# JOB_COMPLETION_INDEX, the shard count given explicitly (SHARDS, equal to completions).
# Outputs go to a shared volume: the ReadWriteMany PersistentVolumeClaim sphere-twin-out of
# k8s-pvc.yaml. Meant for Kubernetes 1.29 or newer (backoffLimitPerIndex is beta, on by
# default, from 1.29; GA from 1.33); `.ci/k8s.sh` validates it against the API schemas of
# 1.29-1.37 with `kubernetes-validate --strict`.
#
#   kubectl apply -f assets/cluster/k8s-pvc.yaml
#   kubectl apply -f assets/cluster/k8s-indexed-job.yaml
#   kubectl wait --for=condition=complete job/sphere-twin-sweep --timeout=2h
#   kubectl apply -f assets/cluster/k8s-merge-job.yaml
#   kubectl wait --for=condition=complete job/sphere-twin-merge --timeout=10m
#
# The image (assets/cluster/Containerfile; build and push it by hand, see its header) holds
# the bundled assets with a release build of `twin` at /app/target/release/twin. A pod that
# fails is retried (up to backoffLimitPerIndex times per index) and skips the runs already
# in its shard's folder.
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
