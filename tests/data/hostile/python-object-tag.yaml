plant: !!python/object/apply:os.system ["echo owned > /tmp/cdm-owned"]
