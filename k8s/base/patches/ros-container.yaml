# Applied to every Deployment labelled paced5g.io/ros=true (the six pods): what makes a
# container a member of this namespace's ROS graph, and the hardening they all share.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: ros-pod
spec:
  template:
    spec:
      # No Docker-link variables: a Service named ros-master would otherwise inject ROS_MASTER_*.
      enableServiceLinks: false
      automountServiceAccountToken: false
      terminationGracePeriodSeconds: 10
      # k8s/cluster/priority-class.yaml: scheduled before, and preempting, ordinary workloads; the
      # kubelet evicts them last under node pressure (k8s/README.md, "Placement and priority")
      priorityClassName: paced5g-control
      affinity:
        # Only on the edge node(s) next to the radio: the operator labels them paced5g.io/edge=true
        nodeAffinity:
          requiredDuringSchedulingIgnoredDuringExecution:
            nodeSelectorTerms:
              - matchExpressions:
                  - key: paced5g.io/edge
                    operator: In
                    values: ["true"]
        # The drone's six pods on one node if they fit (the 30 Hz path crosses four of them); a
        # preference, not a rule, so a full node never leaves a pod Pending. The term's namespace
        # is the pod's own: another drone's stack does not attract this one.
        podAffinity:
          preferredDuringSchedulingIgnoredDuringExecution:
            - weight: 100
              podAffinityTerm:
                topologyKey: kubernetes.io/hostname
                labelSelector:
                  matchLabels:
                    app.kubernetes.io/part-of: paced5g
      # The edge nodes are tainted paced5g.io/edge=true:NoSchedule so that other workloads keep
      # off their cores; these pods tolerate it.
      tolerations:
        - key: paced5g.io/edge
          operator: Equal
          value: "true"
          effect: NoSchedule
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: ros
          imagePullPolicy: IfNotPresent
          env:
            # The master by its Service name; every node dials it there.
            - name: ROS_MASTER_URI
              value: http://ros-master:11311
            # The address a node advertises to the others (no hostNetwork: the pod's own IP).
            - name: ROS_IP
              valueFrom:
                fieldRef:
                  fieldPath: status.podIP
            - name: ROS_HOME
              value: /tmp/ros
            - name: PYTHONUNBUFFERED
              value: "1"
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: tmp
          emptyDir:
            sizeLimit: 256Mi
