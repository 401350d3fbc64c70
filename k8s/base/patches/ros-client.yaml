# Applied to the five node Deployments (paced5g.io/ros-client=true): wait for the master before
# the node starts, and mount the parameter files (the ConfigMap made from the packages' YAML).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: ros-client
spec:
  template:
    spec:
      initContainers:
        - name: wait-for-master
          image: paced5g-edge
          imagePullPolicy: IfNotPresent
          command: ["/usr/local/bin/paced5g-probe", "master", "--wait", "300"]
          env:
            - name: ROS_MASTER_URI
              value: http://ros-master:11311
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          # requests == limits: a pod is Guaranteed only if its init containers are too
          resources:
            requests:
              cpu: 100m
              memory: 64Mi
            limits:
              cpu: 100m
              memory: 64Mi
      containers:
        - name: ros
          volumeMounts:
            - name: config
              mountPath: /etc/paced5g/config
              readOnly: true
      volumes:
        - name: config
          configMap:
            name: paced5g-config
