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
