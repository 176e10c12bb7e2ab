# The shared volume of the sweep and merge Jobs (k8s-indexed-job.yaml, k8s-merge-job.yaml):
# ReadWriteMany, so that every shard's pod and the merge pod mount it at once. The storage
# class must support ReadWriteMany (NFS, CephFS, Azure Files, EFS, ...); name yours in
# storageClassName, or leave it out to take the cluster's default when that supports it.
# A study's outputs are small: the gaussian_roughness study writes about 10 MB.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: sphere-twin-out
spec:
  accessModes:
    - ReadWriteMany
  resources:
    requests:
      storage: 1Gi
