# A recd sweep as a Kubernetes Indexed Job: pod I of `completions` runs the cases whose index is
# I modulo N (JOB_COMPLETION_INDEX; RECD_SHARDS must equal `completions`) and writes
# /out/shard-I-of-N.csv to the shared volume. Then, from any pod or machine with the volume:
#   recd sweep merge /out --sweep /sweeps/paper-fig11-12.toml
#
#   kubectl create configmap recd-sweeps --from-file=cluster/sweeps/
#   kubectl apply -f cluster/kubernetes/recd-sweep-job.yaml
#
# The image is one with `recd` on PATH (build it from this repository: `cargo build --release`,
# then copy target/release/recd into any glibc image). A failed pod is retried by the Job
# (backoffLimitPerIndex) and replaces its shard's file atomically.
apiVersion: batch/v1
kind: Job
metadata:
  name: recd-sweep
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  backoffLimitPerIndex: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: recd
          image: registry.example/recd:latest
          command: ["recd", "sweep", "/sweeps/paper-fig11-12.toml", "--out", "/out"]
          env:
            - name: RECD_SHARDS
              value: "4"
          resources:
            requests:
              cpu: "2"
              memory: 256Mi
          volumeMounts:
            - { name: sweeps, mountPath: /sweeps, readOnly: true }
            - { name: out, mountPath: /out }
      volumes:
        - name: sweeps
          configMap: { name: recd-sweeps }
        - name: out
          persistentVolumeClaim: { claimName: recd-sweep-out }
