%YAML:1.0
 AML:1.0
---
-2c/ cr