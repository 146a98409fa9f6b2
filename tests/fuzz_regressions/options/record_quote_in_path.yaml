camchain: "a\"b\\c\x01.yaml"
